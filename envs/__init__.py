"""Gymnasium environments of mjdetumble (DualArmDetumble-v0 is added by the environment issue)."""
