"""The runnable programs: the command line, batches, the sweep, the live service, the bridge launcher, screenshots."""
