<?xml version="1.0" encoding="UTF-8"?>
<!-- Edges named main_* form the corridor; ramp_* edges feed its acceleration lane.
     Lanes spread to the right of the node line, so main lanes keep their y across edges. -->
<edges>
    <edge id="main_0" from="start" to="merge_begin" numLanes="3" speed="40.0" width="3.5"/>
    <edge id="main_1" from="merge_begin" to="merge_end" numLanes="4" speed="40.0" width="3.5"/>
    <edge id="main_2" from="merge_end" to="end" numLanes="3" speed="40.0" width="3.5"/>
    <!-- the ramp bends in to run parallel to the acceleration lane (centre y = -12.25 m) -->
    <edge id="ramp_0" from="ramp_start" to="merge_begin" numLanes="1" speed="30.0" width="3.5"
          spreadType="center" shape="900.0,-60.0 1050.0,-16.0 1200.0,-12.25"/>
</edges>
