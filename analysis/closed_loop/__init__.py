"""Closed loop: vehicle surge dynamics + controller + inverse gait selector, against a forward model or a device."""
