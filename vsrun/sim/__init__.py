"""vsrun.sim"""
