"""vsrun.safety"""
