"""Control: the exchangeable controllers that decide what the ego does (reactive: SUMO; automated: prediction + planning)."""
