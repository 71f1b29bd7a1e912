"""Comparison controllers: scripted and random floors/ceilings, and (later) raw-action PPO baselines."""
