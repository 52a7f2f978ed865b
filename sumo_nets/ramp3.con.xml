<?xml version="1.0" encoding="UTF-8"?>
<!-- The acceleration lane main_1_0 has no successor: vehicles on it must change left before x = 1450 m. -->
<connections>
    <connection from="ramp_0" to="main_1" fromLane="0" toLane="0"/>
    <connection from="main_0" to="main_1" fromLane="0" toLane="1"/>
    <connection from="main_0" to="main_1" fromLane="1" toLane="2"/>
    <connection from="main_0" to="main_1" fromLane="2" toLane="3"/>
    <connection from="main_1" to="main_2" fromLane="1" toLane="0"/>
    <connection from="main_1" to="main_2" fromLane="2" toLane="1"/>
    <connection from="main_1" to="main_2" fromLane="3" toLane="2"/>
</connections>
