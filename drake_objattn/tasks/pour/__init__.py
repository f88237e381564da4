"""The pouring task: the scripted expert, the GPS problem built from Drake, the almond count."""
