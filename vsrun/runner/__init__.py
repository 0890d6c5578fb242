"""vsrun.runner"""
