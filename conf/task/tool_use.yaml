# Task: tool_use (see docs/objects.md for how suitability is judged).
name: tool_use
