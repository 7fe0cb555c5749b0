#!/bin/bash
# Stage 2 of the soft-RoCE guest, run with the host's own bash and iproute2
# inside the chroot: create the rxe devices, wait for their RoCE v2 GIDs, run
# the command, leave its exit status in /run/tw-guest/rc.
d=/run/tw-guest
. $d/settings
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin HOME=/root LANG=C.UTF-8
console() { echo "[guest $(cut -d' ' -f1 /proc/uptime)] $*" > /dev/console; }
fail() { echo "softroce-vm: $*" >> $d/stderr; dmesg | tail -n 20 >> $d/stderr; echo 125 > $d/rc; sync; exit 125; }
ip link set lo up

# Index of the IPv4-mapped RoCE v2 GID of device $1, read with builtins only:
# the rxe GID table has 1024 entries and a fork costs ~50 ms under emulation.
ipv4_gid() {
  local p=/sys/class/infiniband/$1/ports/1 i g t
  for i in {0..15}; do
    read -r g < $p/gids/$i 2>/dev/null || continue
    [[ $g == 0000:0000:0000:0000:0000:ffff:* ]] || continue
    read -r t < $p/gid_attrs/types/$i 2>/dev/null
    [ "$t" = "RoCE v2" ] && { echo $i; return 0; }
  done
  return 1
}

devs=()
case "$TW_GUEST_SETUP" in
  none) ;;
  lo)
    rdma link add rxe0 type rxe netdev lo || fail "rdma link add rxe0 on lo failed"
    devs=(rxe0); export TW_GUEST_IP0=127.0.0.1 ;;
  veth)
    # Both veth ends stay in the initial namespace: rxe on this kernel serves
    # UDP 4791 only there. Policy routing sends 192.0.2.1 <-> 192.0.2.2 over
    # the veth wire instead of lo (for the bootstrap's TCP as well).
    ip -batch - <<IPB || fail "veth setup failed"
link add veth0 type veth peer name veth1
addr add 192.0.2.1/24 dev veth0
addr add 192.0.2.2/24 dev veth1
link set veth0 mtu $TW_GUEST_MTU up
link set veth1 mtu $TW_GUEST_MTU up
rule add pref 1000 lookup local
rule del pref 0
rule add pref 10 iif lo to 192.0.2.2 lookup 100
rule add pref 11 iif lo to 192.0.2.1 lookup 101
route add 192.0.2.2 dev veth0 src 192.0.2.1 table 100
route add 192.0.2.1 dev veth1 src 192.0.2.2 table 101
IPB
    for f in all default veth0 veth1; do echo 0 > /proc/sys/net/ipv4/conf/$f/rp_filter; done
    echo 1 > /proc/sys/net/ipv4/conf/veth0/accept_local
    echo 1 > /proc/sys/net/ipv4/conf/veth1/accept_local
    rdma link add rxe0 type rxe netdev veth0 || fail "rdma link add rxe0 on veth0 failed"
    rdma link add rxe1 type rxe netdev veth1 || fail "rdma link add rxe1 on veth1 failed"
    devs=(rxe0 rxe1); export TW_GUEST_IP0=192.0.2.1 TW_GUEST_IP1=192.0.2.2 ;;
  rails)
    # Two networks, one veth pair each, as a rank with two rails sees them:
    # rail A rxe0@veth0 192.0.2.1 <-> rxe1@veth1 192.0.2.2, rail B
    # rxe2@veth2 198.51.100.1 <-> rxe3@veth3 198.51.100.2 (policy routing as
    # for veth, so each rail's traffic crosses its own wire).
    ip -batch - <<IPB || fail "rails setup failed"
link add veth0 type veth peer name veth1
link add veth2 type veth peer name veth3
addr add 192.0.2.1/24 dev veth0
addr add 192.0.2.2/24 dev veth1
addr add 198.51.100.1/24 dev veth2
addr add 198.51.100.2/24 dev veth3
link set veth0 mtu $TW_GUEST_MTU up
link set veth1 mtu $TW_GUEST_MTU up
link set veth2 mtu $TW_GUEST_MTU up
link set veth3 mtu $TW_GUEST_MTU up
rule add pref 1000 lookup local
rule del pref 0
rule add pref 10 iif lo to 192.0.2.2 lookup 100
rule add pref 11 iif lo to 192.0.2.1 lookup 101
rule add pref 12 iif lo to 198.51.100.2 lookup 102
rule add pref 13 iif lo to 198.51.100.1 lookup 103
route add 192.0.2.2 dev veth0 src 192.0.2.1 table 100
route add 192.0.2.1 dev veth1 src 192.0.2.2 table 101
route add 198.51.100.2 dev veth2 src 198.51.100.1 table 102
route add 198.51.100.1 dev veth3 src 198.51.100.2 table 103
IPB
    for f in all default veth0 veth1 veth2 veth3; do echo 0 > /proc/sys/net/ipv4/conf/$f/rp_filter; done
    for f in veth0 veth1 veth2 veth3; do echo 1 > /proc/sys/net/ipv4/conf/$f/accept_local; done
    for i in 0 1 2 3; do
      rdma link add rxe$i type rxe netdev veth$i || fail "rdma link add rxe$i on veth$i failed"
    done
    devs=(rxe0 rxe1 rxe2 rxe3)
    export TW_GUEST_IP0=192.0.2.1 TW_GUEST_IP1=192.0.2.2 TW_GUEST_IP2=198.51.100.1 TW_GUEST_IP3=198.51.100.2 ;;
  nic)
    # The network card to the other guest: rxe0 on it, this guest's address.
    nic=""
    for n in /sys/class/net/*; do n=${n##*/}; [ "$n" != lo ] && { nic=$n; break; }; done
    [ -n "$nic" ] || fail "--setup nic: the guest has no network card (--nic missing?)"
    [ -n "$TW_GUEST_IP" ] || fail "--setup nic needs --ip"
    ip addr add "$TW_GUEST_IP/24" dev "$nic" || fail "ip addr add $TW_GUEST_IP on $nic failed"
    ip link set "$nic" mtu "$TW_GUEST_MTU" up || fail "ip link set $nic up failed"
    rdma link add rxe0 type rxe netdev "$nic" || fail "rdma link add rxe0 on $nic failed"
    devs=(rxe0); export TW_GUEST_IP0=$TW_GUEST_IP ;;
  *) fail "unknown --setup '$TW_GUEST_SETUP' (veth, rails, lo, nic or none)" ;;
esac
for i in "${!devs[@]}"; do
  for _ in {1..200}; do ipv4_gid "${devs[$i]}" >/dev/null && break; sleep 0.1; done
  g=$(ipv4_gid "${devs[$i]}") || fail "${devs[$i]} has no RoCE v2 IPv4 GID after 20 s"
  export TW_GUEST_RXE$i=${devs[$i]} TW_GUEST_GID$i=$g
done
export TW_GUEST_DEVS="${devs[*]}"
console "rxe ready: ${devs[*]:-none}"
cd "$TW_GUEST_CWD" || fail "no directory $TW_GUEST_CWD in the guest"
bash $d/command.sh </dev/null >>$d/stdout 2>>$d/stderr
echo $? > $d/rc
sync
