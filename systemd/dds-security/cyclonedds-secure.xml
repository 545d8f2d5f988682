<?xml version="1.0" encoding="UTF-8"?>
<!-- systemd/cyclonedds.xml with DDS Security in the configuration itself, for Cyclone tools
     that take no security settings of their own. tau-controller and tau-cell do not need it:
     [dds] security = true (tau-cell --security) gives the same settings to their participant
     as QoS properties, and those take precedence over this element.
     The identity here is the monitor's: a tool run with it can read the state and nothing else.
     Plugin paths: Debian 12 amd64 (package libddsc0debian); other architectures have their
     own multiarch directory. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface autodetermine="true"/>
      </Interfaces>
    </General>
    <Security>
      <Authentication>
        <Library path="/usr/lib/x86_64-linux-gnu/libddsc0debian/libdds_security_auth.so"
                 initFunction="init_authentication" finalizeFunction="finalize_authentication"/>
        <IdentityCA>file:/etc/tau/dds-security/ca.pem</IdentityCA>
        <IdentityCertificate>file:/etc/tau/dds-security/monitor.pem</IdentityCertificate>
        <PrivateKey>file:/etc/tau/dds-security/monitor.key</PrivateKey>
      </Authentication>
      <AccessControl>
        <Library path="/usr/lib/x86_64-linux-gnu/libddsc0debian/libdds_security_ac.so"
                 initFunction="init_access_control" finalizeFunction="finalize_access_control"/>
        <PermissionsCA>file:/etc/tau/dds-security/ca.pem</PermissionsCA>
        <Governance>file:/etc/tau/dds-security/governance.p7s</Governance>
        <Permissions>file:/etc/tau/dds-security/monitor.permissions.p7s</Permissions>
      </AccessControl>
      <Cryptographic>
        <Library path="/usr/lib/x86_64-linux-gnu/libddsc0debian/libdds_security_crypto.so"
                 initFunction="init_crypto" finalizeFunction="finalize_crypto"/>
      </Cryptographic>
    </Security>
  </Domain>
</CycloneDDS>
