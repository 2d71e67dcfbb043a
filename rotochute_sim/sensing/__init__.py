"""What the lab measures and sends: Vicon markers, the Futaba radio link, the marker estimator (Eqs. 41-48)."""
