"""flexmech.mechanisms"""
