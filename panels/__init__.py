"""Panels: UI only; ``draw()`` reads properties and never computes."""
