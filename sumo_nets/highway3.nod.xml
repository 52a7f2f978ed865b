<?xml version="1.0" encoding="UTF-8"?>
<!-- Straight 3-lane highway, 3 km, along +x. Source of highway3.net.xml (make nets). -->
<nodes>
    <node id="start" x="0.0" y="0.0" type="priority"/>
    <node id="end" x="3000.0" y="0.0" type="priority"/>
</nodes>
