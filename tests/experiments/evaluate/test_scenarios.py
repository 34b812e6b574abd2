from expertnav.experiments.evaluate import default_generalization_world


def test_default_generalization_world():
    assert default_generalization_world("training_arena") == "expert_hall"
    assert default_generalization_world(None) == "expert_hall"
    assert default_generalization_world("expert_hall") == "training_arena"
