"""The arm: loading, its kinematic model, its collision world and task spaces."""
