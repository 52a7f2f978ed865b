<?xml version="1.0" encoding="UTF-8"?>
<!-- 3 lanes of 3.5 m, 40 m/s limit (vehicles' own desired speeds are lower). -->
<edges>
    <edge id="main_0" from="start" to="end" numLanes="3" speed="40.0" width="3.5"/>
</edges>
