"""Metriplectic systems and what is done with one trajectory: the system model,
integration, fixed-step steps and stability.
"""
