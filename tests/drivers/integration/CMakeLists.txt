# The CANopen master with the fake drives on vcan (one binary: each run boots UML once).
tau_add_vcan_test(canopen_master_vcan_test SOURCES master_fake_test.cpp
                  LIBS tau::canopen tau::fake_drive TIMEOUT 240)
