"""vsrun.robot"""
