"""Sensor models and the position observer: the controller's only view of the world."""
