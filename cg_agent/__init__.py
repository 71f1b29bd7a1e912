"""CG-MARL: the Cooperation Graph method."""
