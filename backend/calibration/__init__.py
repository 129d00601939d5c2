"""The cable robot's tau_m calibration, run on the device and kept in the patient's profile (seed 001)."""
