"""The devices: the Backend, ServoBus and Camera interfaces, the AX-12A bus, the USB camera, the simulator."""
