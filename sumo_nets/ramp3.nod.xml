<?xml version="1.0" encoding="UTF-8"?>
<!-- 3-lane highway, 3 km along +x, with an entrance ramp joining an acceleration lane
     (x 1200..1450 m, about 245 m of lane) that ends. Source of ramp3.net.xml (make nets). -->
<nodes>
    <node id="start" x="0.0" y="0.0" type="priority"/>
    <node id="merge_begin" x="1200.0" y="0.0" type="priority"/>
    <node id="merge_end" x="1450.0" y="0.0" type="priority"/>
    <node id="end" x="3000.0" y="0.0" type="priority"/>
    <node id="ramp_start" x="900.0" y="-60.0" type="priority"/>
</nodes>
