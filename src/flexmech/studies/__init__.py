"""flexmech.studies"""
