#!/usr/bin/env bash
# tools/softroce-vm/initramfs.sh KVER OUT: builds the guest's initramfs for
# kernel KVER: static busybox, our stage-1 init, and the modules the guest
# needs with their dependencies in load order, as kmod itself resolves them
# from that kernel's modules.dep (so nothing here is tied to one kernel build).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
kver=$1
out=$2

# virtio + 9p: the host root and the run directory; configfs: rdma_rxe's
# netlink setup; crc32_generic: rxe's ICRC (nothing autoloads it); ib_uverbs
# and rdma_ucm: userspace verbs and rdma_cm; rdma_rxe: soft-RoCE; veth: the
# wire between the two devices; virtio_net: the wire to another guest (--nic).
wanted=(virtio_pci 9pnet_virtio 9p configfs crc32_generic ib_uverbs rdma_ucm rdma_rxe veth virtio_net)

stage=$(mktemp -d /tmp/tw-initramfs.XXXXXX)
trap 'rm -rf "$stage"' EXIT
mkdir -p "$stage"/{bin,dev,proc,sys,newroot,out,modules}
[ -x /bin/busybox ] || { echo "softroce-vm: /bin/busybox missing (apt-get install busybox-static)" >&2; exit 125; }
cp /bin/busybox "$stage/bin/busybox"

declare -A seen=()
: > "$stage/modules/order"
while read -r verb path _; do
  [ "$verb" = insmod ] || continue          # "builtin x" needs nothing
  [ -z "${seen[$path]:-}" ] || continue
  seen[$path]=1
  name=$(basename "$path")
  case "$name" in
    *.ko) cp "$path" "$stage/modules/$name" ;;
    *.ko.xz) xz -dc "$path" > "$stage/modules/${name%.xz}"; name=${name%.xz} ;;
    *.ko.zst) zstd -qdc "$path" > "$stage/modules/${name%.zst}"; name=${name%.zst} ;;
    *) echo "softroce-vm: unknown module format $path" >&2; exit 125 ;;
  esac
  echo "$name" >> "$stage/modules/order"
done < <(modprobe -S "$kver" --show-depends -a "${wanted[@]}")
[ -s "$stage/modules/order" ] || { echo "softroce-vm: no modules resolved for $kver" >&2; exit 125; }

install -m 0755 "$here/init" "$stage/init"
mkdir -p "$(dirname "$out")"
(cd "$stage" && find . | cpio -o -H newc --quiet | gzip -1) > "$out.tmp"
mv "$out.tmp" "$out"
