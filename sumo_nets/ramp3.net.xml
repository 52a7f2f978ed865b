<?xml version="1.0" encoding="UTF-8"?>

<!-- ramp3.net.xml: built by make nets (python -m coop_sim.scenario.networks) from ramp3.nod.xml, ramp3.edg.xml, ramp3.con.xml with netconvert options offset.disable-normalization no-turnarounds -->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="0.00,-60.00,3000.00,0.00" origBoundary="0.00,-60.00,3000.00,0.00" projParameter="!"/>

    <edge id=":merge_begin_0" function="internal">
        <lane id=":merge_begin_0_0" index="0" speed="35.00" length="3.00" width="3.50" shape="1198.49,-12.29 1201.49,-12.25"/>
    </edge>
    <edge id=":merge_begin_1" function="internal">
        <lane id=":merge_begin_1_0" index="0" speed="40.00" length="3.00" width="3.50" shape="1198.49,-8.75 1201.49,-8.75"/>
        <lane id=":merge_begin_1_1" index="1" speed="40.00" length="3.00" width="3.50" shape="1198.49,-5.25 1201.49,-5.25"/>
        <lane id=":merge_begin_1_2" index="2" speed="40.00" length="3.00" width="3.50" shape="1198.49,-1.75 1201.49,-1.75"/>
    </edge>
    <edge id=":merge_end_0" function="internal">
        <lane id=":merge_end_0_0" index="0" speed="40.00" length="8.00" width="3.50" shape="1446.00,-8.75 1454.00,-8.75"/>
        <lane id=":merge_end_0_1" index="1" speed="40.00" length="8.00" width="3.50" shape="1446.00,-5.25 1454.00,-5.25"/>
        <lane id=":merge_end_0_2" index="2" speed="40.00" length="8.00" width="3.50" shape="1446.00,-1.75 1454.00,-1.75"/>
    </edge>

    <edge id="main_0" from="start" to="merge_begin" priority="-1">
        <lane id="main_0_0" index="0" speed="40.00" length="1198.49" width="3.50" shape="0.00,-8.75 1198.49,-8.75"/>
        <lane id="main_0_1" index="1" speed="40.00" length="1198.49" width="3.50" shape="0.00,-5.25 1198.49,-5.25"/>
        <lane id="main_0_2" index="2" speed="40.00" length="1198.49" width="3.50" shape="0.00,-1.75 1198.49,-1.75"/>
    </edge>
    <edge id="main_1" from="merge_begin" to="merge_end" priority="-1">
        <lane id="main_1_0" index="0" speed="40.00" length="244.51" width="3.50" acceleration="1" shape="1201.49,-12.25 1446.00,-12.25"/>
        <lane id="main_1_1" index="1" speed="40.00" length="244.51" width="3.50" shape="1201.49,-8.75 1446.00,-8.75"/>
        <lane id="main_1_2" index="2" speed="40.00" length="244.51" width="3.50" shape="1201.49,-5.25 1446.00,-5.25"/>
        <lane id="main_1_3" index="3" speed="40.00" length="244.51" width="3.50" shape="1201.49,-1.75 1446.00,-1.75"/>
    </edge>
    <edge id="main_2" from="merge_end" to="end" priority="-1">
        <lane id="main_2_0" index="0" speed="40.00" length="1546.00" width="3.50" shape="1454.00,-8.75 3000.00,-8.75"/>
        <lane id="main_2_1" index="1" speed="40.00" length="1546.00" width="3.50" shape="1454.00,-5.25 3000.00,-5.25"/>
        <lane id="main_2_2" index="2" speed="40.00" length="1546.00" width="3.50" shape="1454.00,-1.75 3000.00,-1.75"/>
    </edge>
    <edge id="ramp_0" from="ramp_start" to="merge_begin" priority="-1" spreadType="center" shape="900.00,-60.00 1050.00,-16.00 1200.00,-12.25">
        <lane id="ramp_0_0" index="0" speed="30.00" length="304.86" width="3.50" shape="900.00,-60.00 1050.00,-16.00 1198.49,-12.29"/>
    </edge>

    <junction id="end" type="dead_end" x="3000.00" y="0.00" incLanes="main_2_0 main_2_1 main_2_2" intLanes="" shape="3000.00,-10.50 3000.00,0.00"/>
    <junction id="merge_begin" type="priority" x="1200.00" y="0.00" incLanes="ramp_0_0 main_0_0 main_0_1 main_0_2" intLanes=":merge_begin_0_0 :merge_begin_1_0 :merge_begin_1_1 :merge_begin_1_2" shape="1201.49,0.00 1201.49,-14.00 1198.49,-14.04 1198.49,0.00">
        <request index="0" response="0000" foes="0000" cont="0"/>
        <request index="1" response="0000" foes="0000" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>
    <junction id="merge_end" type="priority" x="1450.00" y="0.00" incLanes="main_1_0 main_1_1 main_1_2 main_1_3" intLanes=":merge_end_0_0 :merge_end_0_1 :merge_end_0_2" shape="1454.00,0.00 1454.00,-10.50 1450.96,-11.41 1449.04,-13.09 1447.81,-13.74 1446.00,-14.00 1446.00,0.00">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="ramp_start" type="dead_end" x="900.00" y="-60.00" incLanes="" intLanes="" shape="899.51,-58.32 900.49,-61.68"/>
    <junction id="start" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,0.00 0.00,-10.50"/>

    <connection from="main_0" to="main_1" fromLane="0" toLane="1" via=":merge_begin_1_0" dir="s" state="M"/>
    <connection from="main_0" to="main_1" fromLane="1" toLane="2" via=":merge_begin_1_1" dir="s" state="M"/>
    <connection from="main_0" to="main_1" fromLane="2" toLane="3" via=":merge_begin_1_2" dir="s" state="M"/>
    <connection from="main_1" to="main_2" fromLane="1" toLane="0" via=":merge_end_0_0" dir="s" state="M"/>
    <connection from="main_1" to="main_2" fromLane="2" toLane="1" via=":merge_end_0_1" dir="s" state="M"/>
    <connection from="main_1" to="main_2" fromLane="3" toLane="2" via=":merge_end_0_2" dir="s" state="M"/>
    <connection from="ramp_0" to="main_1" fromLane="0" toLane="0" via=":merge_begin_0_0" dir="s" state="M"/>

    <connection from=":merge_begin_0" to="main_1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":merge_begin_1" to="main_1" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":merge_begin_1" to="main_1" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from=":merge_begin_1" to="main_1" fromLane="2" toLane="3" dir="s" state="M"/>
    <connection from=":merge_end_0" to="main_2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":merge_end_0" to="main_2" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":merge_end_0" to="main_2" fromLane="2" toLane="2" dir="s" state="M"/>

</net>
