"""vsrun.planning"""
