from expertnav.evaluate import pick_examples


def test_pick_examples_includes_failures():
    eps = [{"end": "goal", "l2": float(i)} for i in range(12)] + [{"end": "collision", "l2": 1.0},
                                                                 {"end": "timeout", "l2": 2.0}]
    idx = pick_examples(eps, 9)
    assert len(idx) == 9 and len(set(idx)) == 9 and {12, 13} <= set(idx)
    assert pick_examples(eps[:2], 9) == [0, 1]
