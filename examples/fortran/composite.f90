! composite.f90: the C interface (tilewire/tilewire.h) from Fortran 2003
! through ISO_C_BINDING, no wrapper library (README, "Use from Fortran").
! Every rank hands in a translucent square at its own place and layer; rank 0
! checks a pixel that three squares cover against float64 front to back.
!   tw-run -n 4 examples/composite_fortran
module tilewire
  use, intrinsic :: iso_c_binding
  implicit none

  integer(c_int), parameter :: TW_OK = 0, TW_OP_UNDER = 0, TW_FORMAT_RGBA8 = 0

  ! Mirrors of the C structures, field for field.
  type, bind(C) :: tw_pipeline_config
    integer(c_int32_t) :: vds_width, vds_height, tile_width, tile_height
    integer(c_int) :: op, format
    real(c_double) :: error_budget_lsb
    type(c_ptr) :: displays
    integer(c_int32_t) :: display_count
    integer(c_size_t) :: packet_bytes
    type(c_ptr) :: user_operator
    integer(c_int32_t) :: max_images_per_rank
  end type

  type, bind(C) :: tw_image
    integer(c_int) :: format
    integer(c_int32_t) :: width, height
    integer(c_size_t) :: stride
    type(c_ptr) :: color, depth
    integer(c_int32_t) :: x, y, layer
  end type

  type, bind(C) :: tw_framebuffer
    integer(c_int) :: format
    integer(c_int32_t) :: display, x, y, w, h
    integer(c_size_t) :: stride
    type(c_ptr) :: color, depth
  end type

  interface
    integer(c_int) function tw_context_open(transport, ctx) bind(C)
      import :: c_int, c_ptr
      type(c_ptr), value :: transport
      type(c_ptr) :: ctx
    end function
    integer(c_int) function tw_context_rank(ctx) bind(C)
      import :: c_int, c_ptr
      type(c_ptr), value :: ctx
    end function
    integer(c_int) function tw_context_size(ctx) bind(C)
      import :: c_int, c_ptr
      type(c_ptr), value :: ctx
    end function
    integer(c_int) function tw_context_barrier(ctx) bind(C)
      import :: c_int, c_ptr
      type(c_ptr), value :: ctx
    end function
    integer(c_int) function tw_context_close(ctx) bind(C)
      import :: c_ptr, c_int
      type(c_ptr), value :: ctx
    end function
    subroutine tw_pipeline_config_init(cfg) bind(C)
      import :: tw_pipeline_config
      type(tw_pipeline_config) :: cfg
    end subroutine
    integer(c_int) function tw_pipeline_create(ctx, cfg, pipe) bind(C)
      import :: c_int, c_ptr, tw_pipeline_config
      type(c_ptr), value :: ctx
      type(tw_pipeline_config), intent(in) :: cfg
      type(c_ptr) :: pipe
    end function
    integer(c_int) function tw_pipeline_destroy(pipe) bind(C)
      import :: c_ptr, c_int
      type(c_ptr), value :: pipe
    end function
    integer(c_int) function tw_composite(pipe, image, timeout) bind(C)
      import :: c_int, c_ptr, c_double, tw_image
      type(c_ptr), value :: pipe
      type(tw_image), intent(in) :: image
      real(c_double), value :: timeout
    end function
    integer(c_int) function tw_framebuffer_get(pipe, fb) bind(C)
      import :: c_int, c_ptr, tw_framebuffer
      type(c_ptr), value :: pipe
      type(tw_framebuffer) :: fb
    end function
    type(c_ptr) function tw_last_error() bind(C)
      import :: c_ptr
    end function
    integer(c_size_t) function strlen(s) bind(C)
      import :: c_size_t, c_ptr
      type(c_ptr), value :: s
    end function
  end interface

contains

  ! The message of this thread's last failed call, as a Fortran string.
  function last_error() result(text)
    character(len=:), allocatable :: text
    character(kind=c_char), pointer :: chars(:)
    integer :: i, n
    n = int(strlen(tw_last_error()))
    call c_f_pointer(tw_last_error(), chars, [n])
    allocate(character(len=n) :: text)
    do i = 1, n
      text(i:i) = chars(i)
    end do
  end function

end module tilewire

program composite_fortran
  use tilewire
  implicit none
  integer, parameter :: side = 64, vds_w = 160, vds_h = 120, px = 40, py = 30
  type(c_ptr) :: ctx = c_null_ptr, pipe = c_null_ptr
  type(tw_pipeline_config) :: cfg
  type(tw_image) :: img
  type(tw_framebuffer) :: fb
  integer(c_int8_t), allocatable, target :: rgba(:)
  integer(c_int8_t), pointer :: shown(:)
  integer :: rank, nranks, r, c, status
  double precision :: acc(4), layer(4), t, worst, got

  if (tw_context_open(c_null_ptr, ctx) /= TW_OK) call fail('tw_context_open')
  rank = tw_context_rank(ctx)
  nranks = tw_context_size(ctx)

  call tw_pipeline_config_init(cfg)  ! under, rgba8, rank 0 shows the VDS
  cfg%vds_width = vds_w
  cfg%vds_height = vds_h
  cfg%tile_width = 32
  cfg%tile_height = 32
  if (tw_pipeline_create(ctx, cfg, pipe) /= TW_OK) call fail('tw_pipeline_create')

  ! A square of one premultiplied colour (bytes above 127 wrap, as C's do).
  allocate(rgba(4 * side * side))
  call square(rank, layer)
  do c = 1, 4
    rgba(c::4) = byte(nint(layer(c) * 255))
  end do
  img%format = TW_FORMAT_RGBA8
  img%width = side
  img%height = side
  img%stride = 0
  img%color = c_loc(rgba)
  img%depth = c_null_ptr
  img%x = 16 * rank
  img%y = 12 * rank
  img%layer = rank
  status = tw_composite(pipe, img, 30d0)
  if (status /= TW_OK) call fail('tw_composite')
  if (tw_framebuffer_get(pipe, fb) /= TW_OK) call fail('tw_framebuffer_get')

  if (c_associated(fb%color)) then
    ! Front to back in float64: the nearest (largest layer) first.
    acc = 0
    do r = nranks - 1, 0, -1
      if (px < 16 * r .or. px >= 16 * r + side .or. py < 12 * r .or. py >= 12 * r + side) cycle
      call square(r, layer)
      layer = nint(layer * 255) / 255d0  ! the bytes each rank handed in
      t = 1 - acc(4)
      acc = acc + t * layer
    end do
    call c_f_pointer(fb%color, shown, [int(fb%stride) * fb%h])
    worst = 0
    do c = 1, 4
      got = iand(int(shown(py * int(fb%stride) + 4 * px + c)), 255)
      worst = max(worst, abs(got - acc(c) * 255))
    end do
    if (worst >= 1) then
      print '(a,f8.4,a)', 'composite_fortran: pixel (40, 30) is ', worst, ' LSB off float64'
      stop 1
    end if
    print '(a,i0,a,4i4,a,f6.4,a)', 'composite_fortran: ', nranks, &
        ' ranks composited through the C interface from Fortran; pixel (40, 30) = (', &
        (iand(int(shown(py * int(fb%stride) + 4 * px + c)), 255), c = 1, 4), &
        '), ', worst, ' LSB from float64'
  end if
  if (tw_context_barrier(ctx) /= TW_OK) call fail('tw_context_barrier')
  if (tw_pipeline_destroy(pipe) /= TW_OK) call fail('tw_pipeline_destroy')
  if (tw_context_close(ctx) /= TW_OK) call fail('tw_context_close')
  deallocate(rgba)  ! the main program's arrays live to the end: free it ourselves

contains

  ! An unsigned byte's value in Fortran's signed one (C reads the same bits).
  integer(c_int8_t) function byte(v)
    integer, intent(in) :: v
    byte = int(merge(v - 256, v, v > 127), c_int8_t)
  end function

  ! Rank r's colour and alpha (premultiplied), in [0, 1].
  subroutine square(r, v)
    integer, intent(in) :: r
    double precision, intent(out) :: v(4)
    double precision :: a
    a = 0.5d0
    v = [a * mod(r, 2), a * 0.5d0, a * (1 - mod(r, 2)), a]
  end subroutine

  subroutine fail(what)
    character(len=*), intent(in) :: what
    print '(a,a,a,a)', 'composite_fortran: ', what, ': ', last_error()
    stop 1
  end subroutine

end program composite_fortran
