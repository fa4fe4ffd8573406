"""A flight's metrics are the same bits whichever fleet it flies in: alone, in a batch of 7, in the
middle of 40 others, or in a different order. (Sweeps and tuners cut their work into tasks of any size.)"""

from sitl_iasmc.control import registry
from sitl_iasmc.fleet import Flight, fly
from sitl_iasmc.params import load_params

CONTROLLERS = registry.names()


def test_the_same_flight_gives_the_same_bits_in_any_batch():
    params = load_params("paper-attitude", overrides=["scenario.duration_s=4"])
    probe = Flight(params, "iasmc", 17)
    others = [Flight(params, CONTROLLERS[n % len(CONTROLLERS)], 100 + n) for n in range(40)]
    alone = fly([probe])[0].run
    in_seven = fly([*others[:3], probe, *others[3:6]])[3].run
    in_forty = fly([*others[:20], probe, *others[20:]])[20].run
    split = fly([*others[:20], probe, *others[20:]], batch_vehicles=6)[20].run
    assert alone == in_seven == in_forty == split
