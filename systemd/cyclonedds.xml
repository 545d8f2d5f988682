<?xml version="1.0" encoding="UTF-8"?>
<!-- /etc/tau/cyclonedds.xml: Cyclone DDS for the cell network. Replace the interface with the
     one that faces the cell controller (<NetworkInterface name="enp1s0"/>); keep the controller
     off the drive bus host's other networks. Under tau-controller.service autodetermine cannot
     tell Wi-Fi from wired (ProcSubset=pid hides /proc/net/wireless): name the interface. Allow
     its subnet in the unit too (20-dds-subnet.conf.example). -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface autodetermine="true"/>
      </Interfaces>
    </General>
  </Domain>
</CycloneDDS>
