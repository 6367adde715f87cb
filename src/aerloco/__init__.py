"""aerloco: energy-efficient quadruped locomotion with Adaptive Energy Regularization on MuJoCo MJX."""

__version__ = "0.1.0"
