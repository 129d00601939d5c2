"""Patient profiles: demographics, anthropometrics, clinical limits, assignments."""
