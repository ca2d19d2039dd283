"""Layer 4: the guider's faces to other programs and people: the PHD2-compatible event server and the web monitor."""
