"""The seed's experiments in lockstep: scenarios, closed-loop following, constant walks, Fig. 5.12 plots."""
