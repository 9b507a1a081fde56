"""The bpy-free engine: rigs, skeleton, gait functions, contact, flight and planning."""
