# Task: handover (see docs/objects.md for how suitability is judged).
name: handover
