"""vsrun.control"""
