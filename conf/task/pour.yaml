# Task: pour (see docs/objects.md for how suitability is judged).
name: pour
