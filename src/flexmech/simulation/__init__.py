"""flexmech.simulation"""
