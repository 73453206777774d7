"""flexmech.control"""
