"""Linear systems shared by the models (their linearizations) and the controllers (designed on
them): :mod:`flexmech.linear.state_space`. Below the models and the controllers in the layers."""
