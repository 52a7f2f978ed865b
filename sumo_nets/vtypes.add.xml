<?xml version="1.0" encoding="UTF-8"?>
<!-- Vehicle types of coop-sim. Dimensions: typical EU vehicles; accel/decel: SUMO defaults for
     passenger cars, trucks from SUMO's vClass "truck" defaults; sigma=0 and speedDev=0 keep runs
     deterministic (desired speeds are set per vehicle by the scenario). The ego (when SUMO drives it, in
     reactive mode) follows IDM, a smooth baseline; other traffic uses SUMO's default Krauss model, which
     closes in on a slower leader without braking early, as drivers about to overtake do. -->
<additional>
    <vType id="ego" vClass="passenger" length="4.8" width="1.9" minGap="2.0" accel="2.6" decel="4.5"
           emergencyDecel="9.0" sigma="0" speedDev="0" carFollowModel="IDM" tau="1.2" color="0,160,255"/>
    <vType id="car" vClass="passenger" length="4.5" width="1.8" minGap="2.0" accel="2.6" decel="4.5"
           emergencyDecel="9.0" sigma="0" speedDev="0" carFollowModel="Krauss" tau="1.0" color="200,200,200"/>
    <vType id="sports_car" vClass="passenger" length="4.4" width="1.9" minGap="1.5" accel="4.0" decel="6.0"
           emergencyDecel="9.0" sigma="0" speedDev="0" carFollowModel="Krauss" tau="0.8" color="255,200,0"/>
    <vType id="truck" vClass="truck" length="16.5" width="2.55" minGap="2.5" accel="1.0" decel="4.0"
           emergencyDecel="7.0" sigma="0" speedDev="0" carFollowModel="Krauss" tau="1.5" maxSpeed="25.0" color="120,120,120"/>
    <vType id="van" vClass="delivery" length="5.5" width="2.0" minGap="2.0" accel="2.0" decel="4.5"
           emergencyDecel="8.0" sigma="0" speedDev="0" carFollowModel="Krauss" tau="1.0" color="255,255,255"/>
</additional>
