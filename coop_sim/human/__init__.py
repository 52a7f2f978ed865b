"""The driver: display model, wire-message validation, gaze selection (Eq. 1-2), recorded sessions, the virtual driver, input sources and the human stage of the loop."""
