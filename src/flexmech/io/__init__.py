"""flexmech.io"""
