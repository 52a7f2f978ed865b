"""The simulator side: the Backend protocol, the SUMO adapter (the only libsumo importer), a scripted fake, traffic spawning, scripted manoeuvres, lane-change detection."""
