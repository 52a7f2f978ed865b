"""The shared vocabulary: frozen step data (vehicles, snapshots, commands, events), road geometry, surrogate safety measures."""
