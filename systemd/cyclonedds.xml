<?xml version="1.0" encoding="UTF-8"?>
<!-- /etc/tau/cyclonedds.xml: Cyclone DDS for the cell network. Replace the interface with the
     one that faces the cell controller; keep the controller off the drive bus host's other
     networks. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface autodetermine="true"/>
      </Interfaces>
    </General>
  </Domain>
</CycloneDDS>
