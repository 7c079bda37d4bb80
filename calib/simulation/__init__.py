"""Simulation of the SFA slider block with stick and slip (kernel + protocols)."""
