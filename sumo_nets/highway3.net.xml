<?xml version="1.0" encoding="UTF-8"?>

<!-- highway3.net.xml: built by make nets (python -m coop_sim.scenario.networks) from highway3.nod.xml, highway3.edg.xml with netconvert options offset.disable-normalization no-turnarounds -->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="0.00,0.00,3000.00,0.00" origBoundary="0.00,0.00,3000.00,0.00" projParameter="!"/>

    <edge id="main_0" from="start" to="end" priority="-1">
        <lane id="main_0_0" index="0" speed="40.00" length="3000.00" width="3.50" shape="0.00,-8.75 3000.00,-8.75"/>
        <lane id="main_0_1" index="1" speed="40.00" length="3000.00" width="3.50" shape="0.00,-5.25 3000.00,-5.25"/>
        <lane id="main_0_2" index="2" speed="40.00" length="3000.00" width="3.50" shape="0.00,-1.75 3000.00,-1.75"/>
    </edge>

    <junction id="end" type="dead_end" x="3000.00" y="0.00" incLanes="main_0_0 main_0_1 main_0_2" intLanes="" shape="3000.00,-10.50 3000.00,0.00"/>
    <junction id="start" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,0.00 0.00,-10.50"/>

</net>
