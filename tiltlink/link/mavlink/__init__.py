"""link/mavlink"""
