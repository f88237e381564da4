"""The sweeping task: the scripted expert (brush pushes the orange into the dustpan)."""
