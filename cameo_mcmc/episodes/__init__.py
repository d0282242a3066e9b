"""Episodes and what is estimated from them: the policy, rollouts, the utility estimator,
the trajectory bootstrap, the curiosity network, the choice of N."""
