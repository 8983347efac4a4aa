"""Pictures for people: contact sheets, the convergence plot, sprite strips for tagging.
"""
