"""Layer 1: the physics -- FE beams, the track stack, vehicles and trains, the contact law, track/train presets."""
