"""Fly the exported vehicle FMU with FMPy: climb to 5 m and hold it (an altitude P-D loop, 100 Hz).

sitl fmu export --out vehicle.fmu && python examples/fmi/fly_exported_fmu.py vehicle.fmu
"""

import sys

from fmpy import extract, instantiate_fmu, read_model_description

path = sys.argv[1] if len(sys.argv) > 1 else "vehicle.fmu"
md = read_model_description(path)
ref = {v.name: v.valueReference for v in md.modelVariables}
fmu = instantiate_fmu(extract(path), md)  # unzip, load, instantiate the co-simulation slave
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.exitInitializationMode()
dt, target, last = 0.01, 5.0, 0.0  # communication step [s] (10 physics steps), set-point [m]
for i in range(1500):  # 15 s
    (altitude,) = fmu.getReal([ref["altitude"]])
    climb, last = (altitude - last) / dt, altitude
    u = min(1.0, max(0.0, 0.5 + 0.1 * (target - altitude) - 0.12 * climb))  # hover ~0.5
    fmu.setReal([ref[f"throttle_{k}"] for k in range(4)], [u] * 4)  # PX4 motor order
    fmu.doStep(currentCommunicationPoint=i * dt, communicationStepSize=dt)
altitude, volts, soc = fmu.getReal([ref["altitude"], ref["bus_voltage"], ref["state_of_charge"]])
print(f"altitude {altitude:.2f} m  bus {volts:.2f} V  state of charge {100 * soc:.2f} %")
fmu.terminate()
fmu.freeInstance()
