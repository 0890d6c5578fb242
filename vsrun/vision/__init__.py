"""vsrun.vision"""
