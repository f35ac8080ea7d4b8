"""Meteor simulation: single-body ablation model (:mod:`bayesmeteor.simulate.ablation`)."""
